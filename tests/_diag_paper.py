"""Shared data for the diagnosis tests: the paper's matrices (Eq. 12, 19, Table 3)."""
import numpy as np

Ra, La, J, f, k = 4.0, 55e-3, 43e-6, 26e-5, 0.002
r = 1.59e-6 * 1e3 * 9.8
S = 1.0
A1 = np.array([[-Ra / La, -k / La, 0], [k / J, -f / J, -r / J], [0, r / S, 0]])
A2 = A1.copy()
A2[2, 2] = -1.0          # -1/(Rh S) with Rh = R/(rho g) = 1
B = np.array([[1 / La], [0.0], [0.0]])
C = np.eye(3)
D = np.zeros((3, 1))
POLES = [-70 + 1j, -70 - 1j, -70]
TABLE4 = [[0.03, 0.1, 0.03], [0.03, 0.1, 0.03]]
MODELS = {"closed": (A1, B, C, D), "open": (A2, B, C, D)}
