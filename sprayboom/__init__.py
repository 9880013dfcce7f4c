"""Command line and the main job of sprayboom."""
