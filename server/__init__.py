"""The pointandgo application: command line now; FastAPI app, live sessions and viser bridge to come."""
