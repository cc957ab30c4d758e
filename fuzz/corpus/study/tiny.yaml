name: tiny
simulator: {dx: 0.03, frames: 5, settle_frames: 1}
dataset: {per_family: 1}
