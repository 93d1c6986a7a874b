"""Laws: the distributions a spec may name and every moment of them the compiler needs.

Takes `Law`s and joint laws from the front end; gives their moments E[w^k cos(a w)^m sin(a w)^n] from
characteristic functions, folded numerically at 50 digits or as closed forms in run-time parameters
(distributions), the moments of joint normal and mixture starts (gaussian), and the table of disturbance
moments a lifted system needs (moment_values).
"""
