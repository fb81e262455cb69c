# The paper's Fig. 3(b) setting: the same planar landmarks and goal [2, 1], a unicycle
# under eq. (unicycle) with k_v = 1, k_w = 2 (mission control.k_v, control.k_w).
landmarks: {A: [0, 0], B: [0, 3], C: [-1, 1.5]}
home: [2, 1]
start: [9, 6]
mission: ../missions/fig3.yaml
camera: {fov_deg: 100, noise_deg: 0.0, dropout: 0.0}
vehicle: {model: unicycle}
arrival_radius_m: 0.1
