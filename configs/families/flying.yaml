# FlyingThings3D-like random objects in front of a textured backdrop.
family: flying
rig: {width: 320, height: 240, fx: [250, 320], baseline: [0.08, 0.2], doffs: 0.0}
disparity: [4, 96]          # requested range [min, max] px; content is placed to fill it
spp: 16
denoise: oidn               # OIDN at 16 spp beats raw 32 spp (docs/realism.md, Denoising)
max_depth: 8
materials: {textured: 0.85, specular: 0.15, transparent: 0.1}
weather: {fog: 0.05, fog_density: [0.01, 0.05], rain: 0.05, snow: 0.05, night: 0.05,
          droplets: 0.05}
sensor: {metering: auto, key: [0.12, 0.22], exposure_ev: [-0.3, 0.3], deliberate_exposure: 0.04,
         white_balance_jitter: 0.05, noise: 1.0, full_well: [10000, 40000],
         read_noise: [0.0004, 0.0016], heavy_noise: 0.05, vignetting: [0.0, 0.3],
         left_right_asymmetry: 0.3, camera_mismatch_gain: 0.08,
         camera_mismatch_colour: 0.03, jpeg: 0.1}
# objects: count; size: log-uniform fraction of the view width at the object's depth;
# depth: log (log-uniform depth) or disparity (uniform disparity); outside: how far
# (fraction of width / height) object centres may lie beyond each image edge
flying: {objects: [12, 30], size: [0.06, 1.0], depth: log, outside: 0.15,
         thin_fraction: 0.1}

# right camera off its calibration in a share of samples (docs/mis-rectification.md)
miscalibration: {probability: 0.2, roll: [-0.1, 0.1], pitch: [-0.15, 0.15], yaw: [-0.1, 0.1],
                 focal_scale: [-0.003, 0.003], cy_offset: [-1.0, 1.0]}

# scikit-image's photographs on 90 % of the textured diffuse and glossy surfaces (none
# twice in a sample; their own random stream, so geometry and lights are as without):
# texture down to the pixel that procedural patterns lack (docs/realism.md, issue 25);
# one copy of a photo spans 0.2-1 of a surface, less magnified than the default 0.3-1.5
# (at every image width: `scale_width` would keep texels per pixel across widths, but the
# demo trained on it did worse on the real Motorcycle pair, docs/training.md)
textures: {pool: "builtin:scikit-image", probability: 0.9, scale: [0.2, 1.0]}
# fine grain down to the texel on 80 % of the procedural textures (photographs have their
# own), then bump maps from the texture on 80 % of the textured surfaces (neither on panes,
# particles or wires; streams of their own, so geometry, lights and ground truth are as
# without): relief of 4-16 texels per unit of luminance, shading that moves with the light
# (docs/scenes.md, "Surface detail")
grain: {probability: 0.8, amplitude: [0.15, 0.4], period: [0.02, 0.08]}
bump: {probability: 0.8, strength: [4.0, 16.0]}
# half the samples lit by an HDR map (all eight built-in ones) instead of the constant
# ambient: real light in the objects' reflections
environments: {probability: 0.5}
