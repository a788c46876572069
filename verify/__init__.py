"""ifpc.verify: generated folders checked against independent references.

The layer above derive and sim: `reference` is a Pinocchio-only model of the same terms (free
flyer with the support constraint eliminated), `checks` compiles a folder and compares every
term with it and with MuJoCo (`ifpc.sim.mjcheck`), term by term (`ifpc verify`).
"""
