"""Subcommands of the ovde command line, one module each."""
