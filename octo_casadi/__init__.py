"""octo_casadi: the dynamic model of the octopus arm (Yekutieli et al. 2005) in CasADi."""
