"""Mapping real laser logs: the settings (:mod:`agents.maplog.config`, light) and the mapping, the
maps' pictures and the held-out scores (:mod:`agents.maplog.mapping`)."""
