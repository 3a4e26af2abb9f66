# The built-in demo, on data hairgraph makes for itself (nothing to download):
#   - a small hairstyle database (a few catalogue styles, fields, mirrors, contact sheet);
#   - a held-out style rendered as the demo photo, with its exact hair mask, ground-truth
#     orientation map and strokes traced from visible strands;
#   - the photo analysis a real photo gets: the 2D orientation map, the head pose (manual:
#     a synthetic head has no face for the detector), and the user's strokes loaded from SVG
#     (-p strokes=auto: proposed from the orientation map instead, see docs/auto_strokes.md).
#   - the large-scale structure: per stroke the best example and strand of the database
#     (Retrieve), their 3D fields combined by the multi-label MRF (Combine), the combined
#     hairstyle grown from the standard roots (Grow) and cut to the photo's hair mask (Cut);
#   - the strand shapes: the visible strands deformed toward the photo's orientation map
#     (Deform2D), 300 clusters whose centre strands get their depth from piecewise helices
#     (HelixFit: the guides), every cluster skinned to its guide (Skin), and the result cut to
#     the mask once more (trim: the final hair).
hairgraph: 1
name: demo
params:
  style: {type: string, default: lob_wavy_side_part, doc: "held-out style rendered as the photo"}
  database_styles:
    type: string
    default: bob_chin,shoulder_straight_centre,long_wavy_side_part,ponytail_high,afro,pixie
    doc: catalogue styles of the demo database (the full one is pipelines/build_database.yaml)
  yaw: {type: float, default: 20.0, doc: "head turn in the demo photo (degrees)"}
  strokes:
    type: path
    default: demo/strokes.svg
    doc: "the user's strokes; auto: proposed from the orientation map (no person at all)"
nodes:
  styles:
    type: GenerateExamples
    params: {styles: "${database_styles}"}
  database:
    type: BuildDatabase
    inputs: {examples: styles.examples}
  hair:
    type: GenerateStyle
    params: {style: "${style}"}
  camera:
    type: ManualCamera
    params: {width: 768, height: 768, yaw: "${yaw}", scale: 2.0, origin: [383.5, 350.0]}
  photo:
    type: RenderPhoto
    inputs: {hair: hair, camera: camera}
    params: {strokes: 6, seed: 3, min_stroke_length: 60.0}
  orient:
    type: OrientationMap
    inputs: {image: photo.image, mask: photo.mask}
  pose:
    type: HeadPose
    inputs: {image: photo.image}
    params: {method: manual, yaw: "${yaw}", scale: 2.0, origin: [383.5, 350.0]}
  strokes:  # map, mask and camera: read by strokes=auto only
    type: Strokes
    inputs: {image: photo.image, map: orient.map, mask: photo.mask, camera: pose.camera}
    params: {path: "${strokes}"}
  inspect:
    type: Inspect
    inputs: {hair: hair}
  # The one example nearest all the strokes (summed Eq. 2): Retrieve gives it the strokes'
  # near-ties and Combine the hair no stroke reaches, the back and sides the photo does not
  # show (on the fidelity benchmark's held-out styles this beats the paper's per-stroke
  # labels on 3D occupancy, depth order and orientation; docs/fidelity.md).
  nearest:
    type: NearestExample
    inputs: {database: database, camera: pose.camera, strokes: strokes}
  retrieve:
    type: Retrieve
    inputs: {database: database, camera: pose.camera, strokes: strokes, image: photo.image,
             prefer: nearest.ranking}
  combine:
    type: Combine
    inputs: {retrieval: retrieve.retrieval, database: database, fallback: nearest.ranking}
  grow:
    type: Grow
    inputs: {field: combine.field, database: database, labels: combine.labels}
  cut:
    type: Cut
    inputs: {hair: grow, camera: pose.camera, mask: photo.mask, database: database}
  # tether 0.3: the strands follow the map's local orientations but do not drift off the
  # silhouette (demo, when 0.3 was chosen: IoU with the mask 0.815 as after Cut, orientation
  # error 28.6° -> 26.4°; without it 0.768 and 22.1°, 9,000 more px of the mask left
  # uncovered; the demo now gives 32.0° -> 27.2°).
  deform:
    type: Deform2D
    inputs: {hair: cut, map: orient.map, camera: pose.camera, database: database}
    params: {tether: 0.3}
  fit:
    type: HelixFit
    inputs: {hair: deform, camera: pose.camera}
  skin:
    type: Skin
    inputs: {hair: fit.hair, guides: fit.guides}
  # The fine stages reshape strands that Cut fitted to the mask: Skin's depth transfer swings
  # some tips past the silhouette (on the demo 449 strands; rendered over the head through the
  # photo's camera, the IoU with the mask is 0.886 before this trim and 0.898 after it), so
  # the final strands are cut to the mask once more.
  trim:
    type: Cut
    inputs: {hair: skin.hair, camera: pose.camera, mask: photo.mask, database: database}
outputs:
  final: trim.hair
  hair: hair.hair
  photo: photo.image
  map: orient.map
  camera: pose.camera
  strokes: strokes.strokes
  combined: cut.hair
