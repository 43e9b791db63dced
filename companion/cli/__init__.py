"""The command-line programs (SPEC 7.1), one module per command."""
