"""FastAPI app: the REST API over the runtime, and the static landing page."""
