"""Frames in (image folders, videos, devices) and the files a run writes."""
