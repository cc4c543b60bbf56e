"""The web UI: server-rendered pages under /ui/ (`app.ui.pages`), served offline by the API."""
