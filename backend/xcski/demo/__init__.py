"""First-run demo: a team, coaches, athletes and sessions with real and *synthetic* recordings."""
