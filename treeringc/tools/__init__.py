"""Tools around the compiler: verification against Monte Carlo (verify, simulate), the linearised
baseline (linearise), plots (plot) and the basis report (basis_report).
"""
