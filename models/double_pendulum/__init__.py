"""The double pendulum (acrobot, pendubot): its parameters (`parameters`), the geometry of its links (`chain`),
its Pinocchio model (`pinocchio_model`) and the CasADi twin that walks that model's tree (`symbolic`)."""
