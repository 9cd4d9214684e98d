# Rooms with shelves, boxes, mirrors, glass and textureless walls.
family: indoor
rig: {width: 320, height: 240, fx: [220, 300], baseline: [0.06, 0.12], doffs: 0.0}
disparity: [3, 48]
spp: 16
denoise: oidn               # OIDN at 16 spp beats raw 32 spp (docs/realism.md, Denoising)
max_depth: 8
materials: {textured: 0.6, specular: 0.2, transparent: 0.15}
weather: {fog: 0.0, rain: 0.0, snow: 0.0, night: 0.1, droplets: 0.0}
sensor: {metering: auto, key: [0.12, 0.22], exposure_ev: [-0.3, 0.3], deliberate_exposure: 0.04,
         white_balance_jitter: 0.08, noise: 1.0, full_well: [8000, 30000],
         read_noise: [0.0005, 0.002], heavy_noise: 0.05, vignetting: [0.0, 0.3],
         left_right_asymmetry: 0.3, jpeg: 0.1}
indoor: {shelves: [1, 3], objects: [3, 8], mirror: 0.5, glass: 0.5, textureless_walls: 0.5}

# right camera off its calibration in a share of samples (docs/mis-rectification.md)
miscalibration: {probability: 0.2, roll: [-0.1, 0.1], pitch: [-0.15, 0.15], yaw: [-0.1, 0.1],
                 focal_scale: [-0.003, 0.003], cy_offset: [-1.0, 1.0]}
