"""The scenario's typed sections, read strictly from YAML and validated once, here."""
