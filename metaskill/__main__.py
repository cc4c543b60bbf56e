"""`python -m metaskill ...`: the CLI, imported as a module (so command modules that import
`metaskill.cli` see one module, not a second copy run as `__main__`)."""

from metaskill.cli import main

main()
