"""Ground station (later issue): async client, MCAP recorder, analysis, Textual TUI."""
