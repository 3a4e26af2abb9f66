# Single-view hair modelling (Hu et al. 2015) on your own photo: point the graph params at a
# portrait, its hair mask and your strokes (SVG drawn over the photo, root to tip):
#
#   hairgraph run pipelines/single_view.yaml -p photo=me.jpg -p mask=me_mask.png \
#       -p strokes=me.strokes.svg -p pose=landmarks -o out/me
#
# No mask drawn? -p mask_method=grabcut makes one from the strokes and the head pose.
# No strokes drawn? -p strokes=auto proposes them from the orientation map (streamlines from
# the scalp, root at the end nearer the projected scalp; docs/auto_strokes.md). It needs a
# mask that does not come from the strokes: with mask_method=grabcut the graph is a cycle
# (mask -> strokes -> mask): use a mask file.
# The defaults run on a rendered portrait shipped beside this file (a synthetic head has no
# face for the detectors, so its pose is given by hand: pose=manual). The database is the
# built-in procedural one, built through the cache on first use (about 3 min on 2 cores;
# pipelines/build_database.yaml builds it too, and `-p database=FOLDER` names another).
# Large-scale structure: NearestExample (the one example nearest all the strokes, a prior for
# the near-ties and the unseen hair) -> Retrieve -> Combine -> Grow -> Cut; strand shapes:
# Deform2D (the orientation map) -> HelixFit (300 guides with helix depth; override
# fit.guides in a DCC to restyle a cluster) -> Skin (every cluster skinned to its guide) ->
# Cut again to the mask (the final hair, trim.hair).
hairgraph: 1
name: single_view
params:
  photo: {type: path, default: single_view/portrait.jpg, doc: "the portrait"}
  mask: {type: path, default: single_view/portrait_mask.png, doc: "its hair mask (white = hair)"}
  mask_method: {type: string, default: file, doc: "file: read mask; grabcut: automatic"}
  strokes:
    type: path
    default: single_view/portrait.strokes.svg
    doc: "strokes, root to tip; auto: proposed from the orientation map"
  pose: {type: string, default: manual, doc: "head pose method: landmarks, auto or manual"}
  yaw: {type: float, default: 20.0, doc: "head turn for pose=manual (degrees)"}
  database: {type: string, default: "builtin:procedural", doc: "a database folder"}
nodes:
  photo:
    type: Photo
    params: {path: "${photo}"}
  mask:
    type: HairMask
    inputs: {image: photo.image, strokes: strokes, camera: pose.camera}
    params: {method: "${mask_method}", path: "${mask}"}
  # map, mask and camera are read by the automatic strokes only (strokes=auto); a strokes
  # file disconnects them, and a mask file disconnects the mask's strokes and camera.
  strokes:
    type: Strokes
    inputs: {image: photo.image, map: orient.map, mask: mask.mask, camera: pose.camera}
    params: {path: "${strokes}"}
  pose:
    type: HeadPose
    inputs: {image: photo.image}
    params: {method: "${pose}", yaw: "${yaw}", scale: 2.0, origin: [383.5, 350.0]}
  orient:
    type: OrientationMap
    inputs: {image: photo.image, mask: mask.mask}
  database:
    type: OpenDatabase
    params: {path: "${database}"}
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
    inputs: {hair: grow, camera: pose.camera, mask: mask.mask, database: database}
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
    inputs: {hair: skin.hair, camera: pose.camera, mask: mask.mask, database: database}
outputs:
  hair: trim.hair
  combined: cut.hair
  map: orient.map
  camera: pose.camera
