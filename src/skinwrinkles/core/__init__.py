"""Infrastructure every stage uses: errors (one line, exit codes), parameters with ranges,
argument checks, the unit table and the memory refusals.
"""
