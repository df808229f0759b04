"""Tools around the ebrake graph: domain isolation, node processes, graph waits, orchestration."""
