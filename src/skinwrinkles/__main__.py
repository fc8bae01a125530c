import sys

from skinwrinkles.cli import main

sys.exit(main())
