"""wrinkles"""
