"""`softarm`: offline work, one module per subcommand."""
