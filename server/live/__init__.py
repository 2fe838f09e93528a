"""Live sessions: each a simulation in a process of its own, driven from the web server.

``LiveSession`` (session.py) is the web server's handle on one session's
process; ``SessionLoop`` (loop.py) runs inside it. Nothing here imports
FastAPI: the web app (server/webapp) composes these with its routes.
"""
