"""drake_coop: cooperative manipulation control on Drake (Heck et al.)."""
