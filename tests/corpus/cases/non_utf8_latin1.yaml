name: café
phases: []
objective: {minimize: "1"}
