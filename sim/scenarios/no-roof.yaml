name: no-roof
description: "ground only: probing finds nothing, the search must give up"
roof:
  present: false
seed: 2
