"""CLI subcommands that need only the numpy core."""
