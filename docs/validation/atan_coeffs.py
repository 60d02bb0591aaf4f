# Regenerates ATAN_R in crates/ratbrdf-eval/src/math.rs: `python3 docs/validation/atan_coeffs.py 11`
# prints the 11 coefficients (lowest degree first) and the measured max relative error
# of the polynomial on |z| <= tan(pi/8) against 60-digit atan. Needs mpmath.
#
# Near-minimax polynomial for atan on |z| <= tan(pi/8):
#   atan(z) = z + z^3 R(z^2),  R(w) = (atan(sqrt w) - sqrt w) / w^1.5
# Chebyshev interpolation of R on [0, W] at high precision, truncated to n
# terms, converted to monomial coefficients in w and rounded to binary64.
import mpmath as mp, random, math, sys
mp.mp.dps = 60
W = mp.tan(mp.pi / 8) ** 2
def R(w):
    if w == 0:
        return mp.mpf(-1) / 3
    s = mp.sqrt(w)
    return (mp.atan(s) - s) / (w * s)
def cheb_coeffs(n):
    # interpolate at Chebyshev points of the first kind on [0, W]
    nodes = [mp.cos(mp.pi * (k + mp.mpf(1) / 2) / n) for k in range(n)]
    vals = [R((x + 1) * W / 2) for x in nodes]
    c = []
    for j in range(n):
        s = sum(vals[k] * mp.cos(mp.pi * j * (k + mp.mpf(1) / 2) / n) for k in range(n))
        c.append(2 * s / n)
    c[0] /= 2
    return c
def to_monomial(c):
    # sum c_j T_j(t), t = 2w/W - 1  -> polynomial in w
    n = len(c)
    # T_j as polynomials in t
    T = [[mp.mpf(1)], [mp.mpf(0), mp.mpf(1)]]
    for j in range(2, n):
        a = [mp.mpf(0)] + [2 * x for x in T[j - 1]]
        b = T[j - 2] + [mp.mpf(0)] * (len(a) - len(T[j - 2]))
        T.append([x - y for x, y in zip(a, b)])
    pt = [mp.mpf(0)] * n
    for j in range(n):
        for i, x in enumerate(T[j]):
            pt[i] += c[j] * x
    # substitute t = alpha w + beta
    alpha, beta = 2 / W, mp.mpf(-1)
    pw = [mp.mpf(0)] * n
    for i in range(n):
        # (alpha w + beta)^i
        for k in range(i + 1):
            pw[k] += pt[i] * mp.binomial(i, k) * alpha ** k * beta ** (i - k)
    return pw
n = int(sys.argv[1]) if len(sys.argv) > 1 else 12
coef = [float(x) for x in to_monomial(cheb_coeffs(n))]
print(n, [repr(x) for x in coef])
def horner(z):
    w = z * z
    r = coef[-1]
    for c in reversed(coef[:-1]):
        r = r * w + c
    return z + z * w * r
TP8 = float(mp.tan(mp.pi / 8))
random.seed(1)
worst = 0.0
for i in range(200000):
    z = random.uniform(-TP8, TP8) if i % 2 else TP8 * (i / 200000.0)
    if z == 0: continue
    ex = mp.atan(mp.mpf(z))
    err = abs((horner(z) - ex) / ex)
    worst = max(worst, float(err))
print("max rel err", worst, "ulps", worst / 2**-53)
