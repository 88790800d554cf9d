# The cart-pole calibrated to the EvolSAC paper's limit (issue 34): Barto, Sutton and Anderson (1983) (see
# barto1983.yml) with both masses and the pole's inertia divided by 7, under the paper's 2.5 N, so that 2.5 N
# moves it exactly as 17.5 N moves the 1.1 kg cart-pole of 1983. The divisor was chosen by a scan of the limit
# of the paper's score (controllers.cartpole_score_limit; benchmarks/cartpole_calibration.py, table in
# reports/cartpole/calibration/scan.csv) against the paper's asymptote of 1.12 s: divisors 6.5-7 give a limit
# of 1.10 s (6: 1.15 s, 7.5: 1.05 s); 7 is the round divisor inside that band. Its limit: 1.10 s, the
# time-optimal swing-up to the upright at rest T* = 1.271 s. Geometry unchanged: uniform rod, centre of mass at
# lc = 0.5 m, tip at L = 1.0 m, inertia mp L^2 / 12.
mc: 0.14285714285714285
mp: 0.014285714285714287
L: 1.0
lc: 0.5
Ic: 0.0011904761904761906
bc: 0.0
bp: 0.0
g: 9.8
force_limit: 2.5
