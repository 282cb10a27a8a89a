"""tacit's command line. Nothing imports this package: it only wires the four stages together."""
