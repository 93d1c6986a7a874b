"""Laws: the distributions a spec may name and every moment of them the compiler needs.

Takes `Law`s and joint laws from the front end; gives their moments E[w^k cos(a w)^m sin(a w)^n] from
characteristic functions (distributions), each family's E[w^k e^{i omega w}] written once (characteristic)
over an arithmetic (arithmetic: mpmath numbers folded at 50 digits, or SymPy closed forms in run-time
parameters); the moments of joint normal and mixture starts (gaussian); the central moments of initial laws
(central_moments); and the table of disturbance moments a lifted system needs (moment_values).
"""
