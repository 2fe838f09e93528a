"""The web app: FastAPI routes, pages, dependencies and error pages.

It holds no simulation: live sessions (server/live) run in processes of
their own, and the study's domain (study/) knows nothing of the web.
"""
