"""SCL, the learned baseline: State-Conditioned Linear Maps (Przystupa et al., ICRA 2023).

``model`` is the network in numpy (the app's inference), ``training`` fits it
with JAX (the optional ``[train]`` dependencies), ``system`` is the control
system that runs it; ``weights/`` holds the committed weights, one file per task.
"""
