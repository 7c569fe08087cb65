"""Estimated (learned-setting) perception building blocks, pure and Zenoh-free.

Stand-ins for the paper's learned components: RootSIFT instead of SuperPoint+LightGlue for
feature association, VLAD over RootSIFT instead of NetVLAD for place recognition, and yaw from
the essential matrix with an online bearing calibration as fallback; a small U-Net trained
on the simulator's masks (run from ONNX by OpenCV dnn) instead of FastSAM for instance masks.
Only numpy/OpenCV here.
"""
