"""Any loaded chain simulated and controlled like the T3KR: the five-bar of examples/robots/ under ERISE+.

Run: ``python examples/any_robot.py`` (the documentation's "Simulating and controlling any loaded chain"
block is an excerpt of this file).
"""

from pathlib import Path

ROBOTS = Path(__file__).resolve().parent / "robots"

if __name__ == "__main__":
    import numpy as np

    from t3kr_pin import PlantParams, load_closed_chain
    from t3kr_pin.chain.compiled import ChainDynamics
    from t3kr_pin.control import make_controller
    from t3kr_pin.sim import Plant, simulate
    from t3kr_pin.trajectories import joint_motion

    chain = load_closed_chain(ROBOTS / "five_bar" / "robot.urdf", ROBOTS / "five_bar" / "robot.yaml")
    dyn = ChainDynamics.from_chain(chain, torque_limit=20.0)            # [N m], joint side
    h = dyn.home
    ref = joint_motion([h, h + 0.15, h], 3.0, 30.0, 600.0, 4e-4, points=dyn.points)   # ruckig, rest to rest
    ctrl = make_controller("erise+", dyn, lambda1=50.0, lambda2=5.0, ks=2.0, beta=0.5)
    result = simulate(Plant.of(dyn, PlantParams()), ref, ctrl)          # the chain's plant: its limit, friction
    print(result.loop, result.metrics().rmse_q_deg)                      # "compiled" and the joint RMSE [deg]
    assert result.loop == "compiled" and not result.failed
    assert np.all(np.isfinite(result.q))
