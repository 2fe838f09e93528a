"""App instances that share one study database (docs/deployment.md).

Each instance has a name (``POINTANDGO_INSTANCE``, by default the host's name: in a
container, its id), registers itself in the database with a heartbeat
(:mod:`server.instances.registry`), and owns what it runs: the trials, live sessions and
replays it started. Their tokens and keys carry the owner's name before a dot
(:mod:`server.instances.names`), so a proxy in front sends every request for one of them
to the instance that runs it; a trial's session token is signed with the secret key the
instances share (:mod:`server.instances.signing`), so any instance can hand a
participant the address of a trial that another runs.
"""
