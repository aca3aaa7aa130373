"""Friction identification: LuGre parameters measured on the table
(docs/friction-identification.md). ``identify.identify_friction`` runs it."""
