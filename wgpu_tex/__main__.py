from wgpu_tex.apps.cli import main

raise SystemExit(main())
