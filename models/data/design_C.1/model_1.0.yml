# Identified parameters of the RealAIGym double pendulum, design C.1, model 1.0.
# Origin: dfki-ric-underactuated-lab/double_pendulum (BSD-3-Clause, (c) DFKI RIC Underactuated Robotics Lab),
# data/system_identification/identified_parameters/design_C.1/model_1.0/model_parameters.yml.
# I1 and I2 are inertias about the joint axes (they already contain m*r^2).
m1: 0.5234602302310271
m2: 0.6255677234174437
l1: 0.2
l2: 0.3
r1: 0.2
r2: 0.25569305436052964
b1: 0.001
b2: 0.001
cf1: 0.16
cf2: 0.12
g: 9.81
I1: 0.031887199591513114
I2: 0.05086984812807257
Ir: 6.287203962819607e-05
gr: 6.0
tl1: 10.0
tl2: 10.0
