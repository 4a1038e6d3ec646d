"""Analysis of simulations and data: material points, layers, decay distances."""
