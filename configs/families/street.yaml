# Driving-like street: lanes, parking, kerbs, buildings of varied facades, poles, wires,
# signs, trees, bushes, fences, cars, puddles.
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
         white_balance_jitter: 0.05, noise: 1.0, full_well: [14000, 52000],
         read_noise: [0.0003, 0.0012], heavy_noise: 0.05, vignetting: [0.0, 0.4],
         left_right_asymmetry: 0.3, camera_mismatch_gain: 0.18,
         camera_mismatch_colour: 0.05, jpeg: 0.15}
# Road: lanes per direction, lane and sidewalk widths (m); parking per side (weights),
# parked cars per parking side, angled parking at parking_angle_deg to the kerb; car
# sizes (m; half corner-to-corner <= 3 m). Buildings: storeys, storey height and window
# bay width (m), wall material weights (glass: curtain walls), shares with balconies,
# upper-storey setbacks and shop windows. Street furniture: poles (and wires between
# them), signs, trees (branching tree_levels times), bushes, a fence.
street:
  cars: [1, 4]
  lanes: [1, 2]
  lane_width: [3.0, 3.6]
  sidewalk: [2.0, 4.0]
  parking: {none: 0.3, parallel: 0.45, angled: 0.25}
  parked: [2, 8]
  parking_angle_deg: [30, 90]
  car_length: [3.6, 5.0]
  car_width: [1.65, 1.95]
  car_height: [1.35, 1.9]
  poles: [2, 5]
  wires: 0.7
  signs: [1, 4]
  trees: [0, 3]
  tree_levels: [3, 4]
  bushes: [0, 6]
  fence: 0.3
  storeys: [2, 7]
  storey_height: [2.8, 3.8]
  bay_width: [2.2, 4.0]
  facade: {brick: 1.0, concrete: 1.0, plaster: 1.0, glass: 0.3}
  balconies: 0.35
  setbacks: 0.3
  shopfronts: 0.4

# right camera off its calibration in a share of samples (docs/mis-rectification.md)
miscalibration: {probability: 0.2, roll: [-0.1, 0.1], pitch: [-0.15, 0.15], yaw: [-0.1, 0.1],
                 focal_scale: [-0.003, 0.003], cy_offset: [-1.0, 1.0]}

# photographs on 90 % of the textured diffuse surfaces (facades, road, kerbs, sidewalks),
# at the real-world tile sizes of its own textures: crops of the bpy environment maps
# (city, courtyard, forest, sunrise, sunset, interior; docs/scenes.md, Texture pools):
# texture down to the pixel. The sensor has less shot and read noise than the other
# families' (full_well, read_noise above) so that the photos' fine detail, which the
# wavelet noise estimate counts as noise, leaves noise sigma inside the real range; the
# twin cameras differ a little more in gain and colour (docs/realism.md, issue 25)
textures: {pool: "builtin:environments", probability: 0.9}
# fine grain down to the texel on 80 % of the procedural textures (photographs have their
# own), then bump maps from the texture on 80 % of the textured surfaces (neither on panes,
# particles or wires; streams of their own, so geometry, lights and ground truth are as
# without): relief of 4-16 texels per unit of luminance, shading that moves with the light
# (docs/scenes.md, "Surface detail")
grain: {probability: 0.8, amplitude: [0.15, 0.4], period: [0.02, 0.08]}
bump: {probability: 0.8, strength: [4.0, 16.0]}
# half the samples lit by an HDR map instead of the sun-sky or overcast sky: real skies in
# the glass, puddles and wet road
environments: {probability: 0.5, maps: [city, courtyard, forest, sunrise, sunset]}
