"""Algebra: from the spec's dynamics to a complete moment basis.

Takes a `Spec` and the laws' moments; gives a `Completion` (basis and update relations). It owns lifting
(angles to cos/sin pairs, polynomial rings: lift), the dependence graph of the states (dependence), the
TreeRing search and its budget (treering), the diagnosis of a system without a finite closure (closure),
central coordinates (central, central_exact), the generator of a continuous-time SDE and its exact flow
(generator), and chance constraints lifted into the basis (constraints).
"""
