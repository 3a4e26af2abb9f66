# hairgraph warmup: the demo's chain at toy sizes, cooked once so that numba compiles (and
# caches next to the sources) every kernel the real graphs call, with the same argument types.
# `make install` runs it; nothing here is a result.
hairgraph: 1
name: warmup
nodes:
  styles:
    type: GenerateExamples
    params: {styles: "bob_chin,ponytail_high", roots: 400, samples: 100, workers: 1}
  database:
    type: BuildDatabase
    inputs: {examples: styles.examples}
    params: {roots: 400, workers: 1}
  hair:
    type: GenerateStyle
    params: {style: lob_wavy_side_part, roots: 400}
  camera:
    type: ManualCamera
    params: {width: 256, height: 256, yaw: 20.0, scale: 0.66, origin: [127.5, 116.0]}
  photo:
    type: RenderPhoto
    inputs: {hair: hair, camera: camera}
    params: {strokes: 3, seed: 3, min_stroke_length: 20.0}
  orient:
    type: OrientationMap
    inputs: {image: photo.image, mask: photo.mask}
  retrieve:
    type: Retrieve
    inputs: {database: database, camera: camera, strokes: photo.strokes, image: photo.image}
  combine:
    type: Combine
    inputs: {retrieval: retrieve.retrieval, database: database}
  grow:
    type: Grow
    inputs: {field: combine.field, database: database, labels: combine.labels}
  cut:
    type: Cut
    inputs: {hair: grow, camera: camera, mask: photo.mask, database: database}
  deform:
    type: Deform2D
    inputs: {hair: cut, map: orient.map, camera: camera, database: database}
    params: {tether: 0.3}
  fit:
    type: HelixFit
    inputs: {hair: deform, camera: camera}
    params: {clusters: 20}
  skin:
    type: Skin
    inputs: {hair: fit.hair, guides: fit.guides}
outputs:
  final: skin.hair
