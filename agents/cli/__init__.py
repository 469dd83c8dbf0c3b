"""What the command-line scripts share: the parser, argument types and the help layout
(:mod:`agents.cli.arguments`)."""
