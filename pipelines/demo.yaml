# The built-in demo: procedural strands, resampled to the paper's 100 samples per strand,
# with statistics and a preview picture. Grows toward the full single-view pipeline as the
# hair nodes land.
hairgraph: 1
name: demo
params:
  strands: {type: int, default: 10000, doc: number of demo strands}
nodes:
  tuft:
    type: GenerateCurves
    params: {count: "${strands}", points: 60, length: 160.0, curl_radius: 6.0, seed: 7}
  resample:
    type: Resample
    inputs: {hair: tuft.hair}
    params: {samples: 100}
  inspect:
    type: Inspect
    inputs: {hair: resample.hair}
outputs:
  hair: resample.hair
