# Rooms of varied shape (box, L, corridor, open plan) with furniture, windows, mirrors,
# glass, boxes and balls and (sometimes) textureless walls.
family: indoor
rig: {width: 320, height: 240, fx: [220, 300], baseline: [0.06, 0.12], doffs: 0.0}
disparity: [3, 48]
spp: 16
denoise: oidn               # OIDN at 16 spp beats raw 32 spp (docs/realism.md, Denoising)
max_depth: 8
materials: {textured: 0.8, specular: 0.2, transparent: 0.15}
weather: {fog: 0.0, rain: 0.0, snow: 0.0, night: 0.1, droplets: 0.0}
sensor: {metering: auto, key: [0.2, 0.32], metering_clip: 0.04, exposure_ev: [-0.3, 0.3],
         deliberate_exposure: 0.04, white_balance_jitter: 0.08, noise: 1.0, full_well: [16000, 64000],
         read_noise: [0.0003, 0.0012], heavy_noise: 0.05, vignetting: [0.0, 0.3],
         left_right_asymmetry: 0.3, camera_mismatch_gain: 0.08,
         camera_mismatch_colour: 0.03, jpeg: 0.1}
# Room: layout weights; width (open_width for open plans, corridor_width for corridors),
# height and camera_height in metres (widened / raised where the near depth needs); the
# back wall at `depth` (fraction of the near-to-far span); yaw (rad, |yaw| <= 0.6) turns
# the room about the vertical. windows: count, exterior plane (else sky) and glazing
# shares. furniture: count, kinds (weights), size multiplier. objects: boxes and balls on
# the floor and furniture; mirrors and glass panes: counts (on walls or free-standing).
indoor:
  layout: {box: 0.35, l_shape: 0.2, corridor: 0.2, open_plan: 0.25}
  width: [3.0, 7.0]
  open_width: [6.0, 12.0]
  corridor_width: [1.2, 2.2]
  depth: [0.6, 1.0]
  height: [2.4, 3.2]
  camera_height: [1.0, 1.7]
  yaw: [-0.35, 0.35]
  partitions: [1, 3]
  windows: [0, 2]
  window_backdrop: 0.5
  window_glass: 0.7
  furniture: [2, 6]
  furniture_kinds: {table: 1.0, chair: 0.6, shelf: 1.0, cabinet: 1.0, sofa: 0.7, lamp: 0.5}
  furniture_scale: [0.85, 1.15]
  objects: [3, 8]
  mirrors: [0, 2]
  glass: [0, 2]
  textureless_walls: 0.15

# right camera off its calibration in a share of samples (docs/mis-rectification.md)
miscalibration: {probability: 0.2, roll: [-0.1, 0.1], pitch: [-0.15, 0.15], yaw: [-0.1, 0.1],
                 focal_scale: [-0.003, 0.003], cy_offset: [-1.0, 1.0]}

# scikit-image's photographs on 90 % of the textured diffuse and glossy surfaces, as in
# flying; with 15 % textureless rooms, a brighter key and lamps allowed to clip (4 % of the
# pixels), rooms reach a real room photograph's texture and level (docs/realism.md)
textures: {pool: "builtin:scikit-image", probability: 0.9}
# fine grain down to the texel on 80 % of the procedural textures (photographs have their
# own), then bump maps from the texture on 80 % of the textured surfaces (neither on panes,
# particles or wires; streams of their own, so geometry, lights and ground truth are as
# without): relief of 4-16 texels per unit of luminance, shading that moves with the light
# (docs/scenes.md, "Surface detail")
grain: {probability: 0.8, amplitude: [0.15, 0.4], period: [0.02, 0.08]}
bump: {probability: 0.8, strength: [4.0, 16.0]}
# half the samples with an HDR map outside (the five daylight ones) instead of the
# constant ambient: real views through the windows, in mirrors and glass
environments: {probability: 0.5, maps: [city, courtyard, forest, sunrise, sunset]}
