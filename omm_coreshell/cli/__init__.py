"""The command line: ``main`` (the parser and the subcommand table), ``errors`` (failures into
exit codes), and one module per subcommand.  Nothing outside this package imports it."""
