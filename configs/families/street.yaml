# Driving-like street: road, kerbs, buildings, poles, wires, trees, cars, puddles.
family: street
rig: {width: 320, height: 240, fx: [260, 300], baseline: [0.1, 0.3], doffs: 0.0}
disparity: [1.5, 32]
spp: 16
denoise: oidn               # OIDN at 16 spp beats raw 32 spp (docs/realism.md, Denoising)
max_depth: 8
materials: {textured: 0.9, specular: 0.2, transparent: 0.05}
weather: {fog: 0.15, fog_density: [0.01, 0.06], rain: 0.2, snow: 0.1, night: 0.15,
          droplets: 0.1}
sensor: {metering: auto, key: [0.12, 0.22], exposure_ev: [-0.3, 0.3], deliberate_exposure: 0.04,
         white_balance_jitter: 0.05, noise: 1.0, full_well: [8000, 30000],
         read_noise: [0.0005, 0.002], heavy_noise: 0.05, vignetting: [0.0, 0.4],
         left_right_asymmetry: 0.3, jpeg: 0.15}
street: {cars: [1, 4], poles: [2, 5], trees: [0, 3], wires: 0.7, fence: 0.3}

# right camera off its calibration in a share of samples (docs/mis-rectification.md)
miscalibration: {probability: 0.2, roll: [-0.1, 0.1], pitch: [-0.15, 0.15], yaw: [-0.1, 0.1],
                 focal_scale: [-0.003, 0.003], cy_offset: [-1.0, 1.0]}
