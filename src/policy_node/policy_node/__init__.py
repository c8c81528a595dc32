"""policy_node: serves a raw controller on the graph (the LQR baseline, or a trained policy as
TorchScript, ONNX or an SB3 zip); the policies it serves are trained by ``policy_training``."""
