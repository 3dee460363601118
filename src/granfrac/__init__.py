"""granfrac: fracture of cemented granular materials with the discrete element method.

Importing the package loads nothing else, so that the command line starts at once.
"""

__version__ = "0.1.0"
