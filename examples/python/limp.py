"""The Python example of the README: the walk with the right leg at a fifth of its strength.

    pip install .                      # at the repository's root: builds and installs `sinew`
    python examples/python/limp.py     # writes limp.mot and prints the verdict
"""

import sinew

model = sinew.load_model("gait2392")  # or a path to .osim / Sinew .json
motion = sinew.open_motion("walk", model=model)  # or a .bvh / .mot / .json path
result = sinew.transform(motion, conditions={"strength": {"right_leg": 0.2}}, window=(0, 1.6))
result.save("limp.mot")
report = result.report  # a dict, as `sinew transform --report` writes it
for p in report["passes"]:
    print(f"{p['name']:>12}: J {p['before']['j']:.3e} -> {p['after']['j']:.3e}, {p['iterations']} iterations, {p['status']}")
print(f"{result.verdict}: {result.message} -> limp.mot")

so = sinew.static_optimization(motion)  # numpy arrays: forces, activations, residuals
soleus = so["forces"][:, so["force_names"].index("soleus_r")]
print(f"static optimization: {so['forces'].shape[0]} frames, peak soleus_r {soleus.max():.0f} N")
