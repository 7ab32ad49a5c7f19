"""Sections 7.5-7.6 on the discrete racetracks: Figs. 5 and 7, Tables 5 and 6, the track map."""
