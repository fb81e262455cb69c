# A small bench for tests and a first look: two worlds, 10 starts each, two noise levels.
worlds:
  - ../worlds/default.yaml
  - ../worlds/paper_fig3_2d.yaml
starts: 10
noise_deg: [0.0, 0.5]
dropout: [0.0]
controllers: [paper, robust, paper+mean, paper+linear, alv, tron]
