# One case of the fidelity benchmark (benchmarks/fidelity.py, ALGORITHMS §10): a held-out
# catalogue style rendered as the photo, with its exact mask and strokes traced from its own
# visible strands, reconstructed against a database that does not hold it (built with
# pipelines/build_database.yaml -p exclude=...). One cook gives every variant:
#   baseline.hair  (a) the single nearest example (summed Eq. 2 over the strokes), as is;
#   cut.hair       (b) the structure: Retrieve + Combine + Grow + Cut;
#   deform.hair    (c) + Deform2D;
#   trim.hair      (d) the full pipeline: + HelixFit + Skin (and the final trim).
#   hairgraph run pipelines/fidelity.yaml -p database=DB -p style=quiff -p yaw=30 -o out/case
hairgraph: 1
name: fidelity
params:
  database:
    type: string
    default: "builtin:procedural"
    doc: "the held-out database folder (the built-in one holds every style: not held out)"
  style: {type: string, default: quiff, doc: "the held-out catalogue style"}
  yaw: {type: float, default: 0.0, doc: "head turn (degrees)"}
  pitch: {type: float, default: 0.0, doc: "head tilt (degrees)"}
  strokes: {type: int, default: 6, doc: "strokes traced from visible strands (at most 12)"}
  auto: {type: bool, default: false, doc: "automatic strokes from the photo alone instead"}
  seed: {type: int, default: 0, doc: "seed of the photo's shading and the strokes"}
  hair_r: {type: float, default: 0.23, doc: "hair albedo, linear red"}
  hair_g: {type: float, default: 0.14, doc: "hair albedo, linear green"}
  hair_b: {type: float, default: 0.08, doc: "hair albedo, linear blue"}
  light_x: {type: float, default: -0.35, doc: "light direction, camera frame x (right)"}
  light_y: {type: float, default: -0.55, doc: "light direction, camera frame y (down)"}
nodes:
  database:
    type: OpenDatabase
    params: {path: "${database}"}
  hair:
    type: GenerateStyle
    params: {style: "${style}"}
  camera:
    type: ManualCamera
    params: {width: 768, height: 768, yaw: "${yaw}", pitch: "${pitch}", scale: 2.0,
             origin: [383.5, 350.0]}
  # 12 strokes traced once per photo (spread by farthest-point sampling); a case keeps the
  # first `strokes` of them, so the 3-, 6- and 12-stroke cases of a view share the photo and its
  # orientation map, and their stroke sets are nested.
  photo:
    type: RenderPhoto
    inputs: {hair: hair, camera: camera}
    params: {strokes: 12, seed: "${seed}", min_stroke_length: 60.0,
             hair_color: ["${hair_r}", "${hair_g}", "${hair_b}"],
             light: ["${light_x}", "${light_y}", -0.76]}
  # The automatic strokes (Strokes method auto) from the photo alone, once per photo; they
  # reach the reconstruction only with auto=true (ChooseStrokes drops the input otherwise).
  auto:
    type: Strokes
    inputs: {image: photo.image, map: orient.map, mask: photo.mask, camera: camera}
    params: {method: auto}
  strokes:
    type: ChooseStrokes
    inputs: {strokes: photo.strokes, auto: auto.strokes}
    params: {count: "${strokes}", auto: "${auto}"}
  orient:
    type: OrientationMap
    inputs: {image: photo.image, mask: photo.mask}
  baseline:
    type: NearestExample
    inputs: {database: database, camera: camera, strokes: strokes}
  retrieve:
    type: Retrieve
    inputs: {database: database, camera: camera, strokes: strokes, image: photo.image,
             prefer: baseline.ranking}
  combine:
    type: Combine
    inputs: {retrieval: retrieve.retrieval, database: database, fallback: baseline.ranking}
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
  skin:
    type: Skin
    inputs: {hair: fit.hair, guides: fit.guides}
  trim:
    type: Cut
    inputs: {hair: skin.hair, camera: camera, mask: photo.mask, database: database}
outputs:
  final: trim.hair
  structure: cut.hair
  deformed: deform.hair
  baseline: baseline.hair
  truth: hair.hair
  camera: camera
  mask: photo.mask
