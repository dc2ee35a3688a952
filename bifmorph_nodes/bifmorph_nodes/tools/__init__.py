"""Tools over the nodes: launcher, sessions, soak, test helpers, scenarios, campaign, benches."""
