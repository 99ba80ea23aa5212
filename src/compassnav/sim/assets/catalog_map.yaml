# Reviewed map from Sweet Home 3D catalog models (Debian sweethome3d-furniture 1.8) to the
# project's goal categories and to distractors by room type (issue 19, item 1).
#
# How it was reviewed: every candidate found by name (chair|stool|seat|bench|sofa|couch|
# bed|crib|futon|toilet|urinal|bidet|tv|screen|monitor|imac|laptop|plant|flower|vase|
# tree|...) was rendered with compassnav.sim.assets.review.contact_sheet (the ray
# renderer, three-quarter front view, vertex colours from the textures) and looked at;
# what is kept below is what a person calls by the category's name in a house. Models
# the catalog files under "Exterior", "Vehicles" or "Characters" (the whole Reallusion
# catalog is people) are left out wholesale: they do not belong indoors. The renders
# also confirmed the frame: every model's front (a toilet's bowl, a TV's screen, a bed's
# foot) faces +x after loading.
#
# Entries: id (the catalog's id#N value), rooms (room types it suits), and for chairs
# `use` (dining: around tables; desk: at desks; lounge: armchairs). A model whose MTL
# names a texture the archive lacks is drawn in its diffuse colour (loader
# missing_textures="diffuse"), as Sweet Home 3D draws it; the review saw it that way.

schema: 1
room_types: [living_room, bedroom, kitchen, bathroom, dining_room, office, hallway]
distractor_categories: [table, desk, cabinet, counter, bathtub, sink, shelf, wardrobe, fridge, lamp]

goals:
  chair:
    # Kept: dining chairs, armchairs and office chairs. Left out after review: backless
    # stools (Stool, Bar stool, kitchen_stool: not "chair" in HM3D / mpcat40, which has
    # stool apart), benches and the piano bench, Puff (a bean bag), Ryokan chair (a
    # floor seat, unrecognisable at agent height), Baby high chair, the child-sized
    # chairs (childChair 0.67 m, children_chair 0.51 m), Class seat (chair with a desk
    # arm), Abdominal bench, Wheelchair, Workbench, "Seat Leon" (a car), and every
    # Exterior seat (deck, beach, relax, cafe, teck, rattan chairs).
    - {id: "Scopia#bar_chair", use: dining, rooms: [kitchen]}
    - {id: "Blend Swap CC-0#antiqueChair", use: dining, rooms: [dining_room, living_room]}
    - {id: "Blend Swap CC-0#chair", use: dining, rooms: [dining_room, kitchen, living_room]}
    - {id: "Blend Swap CC-0#chair2", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Blend Swap CC-0#chairWithCushion", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Blend Swap CC-0#designChair", use: dining, rooms: [dining_room, kitchen, living_room]}
    - {id: "Blend Swap CC-0#oakChair", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Blend Swap CC-0#osakaChair", use: dining, rooms: [dining_room, kitchen, office]}
    - {id: "Blend Swap CC-0#plasticChair", use: dining, rooms: [dining_room, kitchen, office]}
    - {id: "Blend Swap CC-0#sillaBlanca", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Blend Swap CC-0#thonet", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Blend Swap CC-BY#cafe_set_mota_chair", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Blend Swap CC-BY#cafe_set_tonon_chair", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Blend Swap CC-BY#chair3", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Blend Swap CC-BY#chair4", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Blend Swap CC-BY#chairWithCushion", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Blend Swap CC-BY#ella_chair_f", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Blend Swap CC-BY#foldingChair", use: dining, rooms: [dining_room, kitchen, office]}
    - {id: "Blend Swap CC-BY#kitchenChair", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Blend Swap CC-BY#leaf_chair", use: dining, rooms: [dining_room, living_room]}
    - {id: "Blend Swap CC-BY#plaidChair", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Kator Legaz#dining-chair", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Scopia#chair", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Scopia#chair3", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Scopia#chair4", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Scopia#plastic_chair", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Scopia#tubular_chair", use: dining, rooms: [dining_room, kitchen, office]}
    - {id: "Scopia#white_kitchen_chair", use: dining, rooms: [dining_room, kitchen]}
    - {id: "Kator Legaz#office-chair", use: desk, rooms: [office, bedroom]}
    - {id: "Scopia#kids_desk_chair", use: desk, rooms: [office, bedroom]}
    - {id: "Scopia#office_chair", use: desk, rooms: [office, bedroom]}
    - {id: "Blend Swap CC-0#armchair", use: desk, rooms: [office]}
    - {id: "Blend Swap CC-0#armchair2", use: lounge, rooms: [living_room, bedroom]}
    - {id: "Blend Swap CC-0#modernArmchair", use: lounge, rooms: [living_room, office]}
    - {id: "Blend Swap CC-0#winchesterArmchair", use: lounge, rooms: [living_room]}
    - {id: "Blend Swap CC-BY#armchair1", use: lounge, rooms: [living_room, bedroom]}
    - {id: "Blend Swap CC-BY#armChair2", use: lounge, rooms: [living_room, office]}
    - {id: "Blend Swap CC-BY#fotel", use: lounge, rooms: [living_room, bedroom]}
    - {id: "Kator Legaz#chair-ottoman", use: lounge, rooms: [living_room]}
    - {id: "Kator Legaz#mid-century-chair", use: lounge, rooms: [living_room, office]}
    - {id: "Scopia#armchair", use: lounge, rooms: [living_room, bedroom]}
    - {id: "Scopia#armchair1", use: lounge, rooms: [living_room, bedroom]}
    - {id: "Scopia#armchair2", use: lounge, rooms: [living_room, bedroom]}
    - {id: "Scopia#armchair3", use: lounge, rooms: [living_room, bedroom]}
    - {id: "Scopia#modern_armchair", use: lounge, rooms: [living_room, office]}

  sofa:
    # Kept: every sofa, couch and corner sofa, and the closed convertible sofa and the
    # futon couch (both read as sofas). Left out: the opened convertible (it is a bed
    # then) and the Exterior rattan sofa.
    - {id: "Scopia#convertible-sofa-BZ-closed", rooms: [living_room, bedroom, office]}
    - {id: "Blend Swap CC-0#L_shaped_sofa", rooms: [living_room]}
    - {id: "Blend Swap CC-0#couch", rooms: [living_room]}
    - {id: "Blend Swap CC-0#couch2", rooms: [living_room]}
    - {id: "Blend Swap CC-0#sofa", rooms: [living_room]}
    - {id: "Blend Swap CC-0#sofa2", rooms: [living_room, office]}
    - {id: "Blend Swap CC-0#winchesterSofa", rooms: [living_room]}
    - {id: "Blend Swap CC-BY#cornerSofa", rooms: [living_room]}
    - {id: "Blend Swap CC-BY#couch3", rooms: [living_room]}
    - {id: "Blend Swap CC-BY#sofa2", rooms: [living_room, office]}
    - {id: "Blend Swap CC-BY#sofa3", rooms: [living_room]}
    - {id: "Kator Legaz#futon-couch", rooms: [living_room, office]}
    - {id: "Kator Legaz#mid-century-bench-sofa", rooms: [living_room]}
    - {id: "Kator Legaz#mid-century-sofa", rooms: [living_room, office]}
    - {id: "Scopia#beige_sofa", rooms: [living_room]}
    - {id: "Scopia#beige_sofa_2seats", rooms: [living_room, office]}
    - {id: "Scopia#burlap_sofa", rooms: [living_room]}
    - {id: "Scopia#clear_sofa", rooms: [living_room]}
    - {id: "Scopia#leather_sofa", rooms: [living_room, office]}
    - {id: "Scopia#simple_sofa", rooms: [living_room]}
    - {id: "Scopia#sofa_white_beige", rooms: [living_room]}

  bed:
    # Kept: double, single, child, bunk, captain's and day beds, and the crib (ImageNet's
    # "crib" is one of the bed classes the realism benchmark counts). Left out: the
    # Hospital bed (not a house), Air mattress and Futon (flat mattresses, 0.16-0.18 m),
    # the Baby rocking bed (a cradle), the Mezzanine bed (a loft with stairs and a desk;
    # the mattress sits above the camera) and the opened convertible sofa.
    - {id: "Blend Swap CC-0#bed1", rooms: [bedroom]}
    - {id: "Blend Swap CC-0#bed2", rooms: [bedroom]}
    - {id: "Blend Swap CC-0#bed3", rooms: [bedroom]}
    - {id: "Blend Swap CC-0#bedWithTexture", rooms: [bedroom]}
    - {id: "Blend Swap CC-BY#bunkBed", rooms: [bedroom]}
    - {id: "Blend Swap CC-BY#juniorBed", rooms: [bedroom]}
    - {id: "Blend Swap CC-BY#lettoCloud", rooms: [bedroom]}
    - {id: "Scopia#bed1", rooms: [bedroom]}
    - {id: "Scopia#captains-bed", rooms: [bedroom]}
    - {id: "Scopia#children_bed", rooms: [bedroom]}
    - {id: "Scopia#crib", rooms: [bedroom]}
    - {id: "Scopia#day_bed_frame", rooms: [bedroom]}
    - {id: "Scopia#iron_bed", rooms: [bedroom]}

  toilet:
    # Kept: the three toilet units (bowl, seat, cistern). Left out after review: both
    # "Toilet paper dispenser"s (a roll holder), the Toilet brush, the Bidet (no seat or
    # cistern; a different fixture), the Potty (a child's plastic potty) and both
    # Urinals (not fitted in houses).
    - {id: "Blend Swap CC-0#toiletsUnit", rooms: [bathroom]}
    - {id: "Blend Swap CC-BY#modernToilet", rooms: [bathroom]}
    - {id: "Blend Swap CC-BY#toilets_unit_jay_hardy", rooms: [bathroom]}

  tv_monitor:
    # Kept: the TVs and the two all-in-one iMac monitors. Left out: laptops and the
    # iBook (a laptop is not a TV or monitor), the TV remote, the TV stand and the
    # Television cabinet (furniture without a screen; they are cabinets below), the
    # Contemporary living room wall unit (shelves around a small TV), the Japanese
    # "Screen" (a folding partition), the Screen door and the Intercom with screen.
    - {id: "Blend Swap CC-0#led_tv", rooms: [living_room, bedroom]}
    - {id: "Scopia#tv", rooms: [living_room, bedroom]}
    - {id: "Scopia#wall-flat-tv", rooms: [living_room, bedroom]}
    - {id: "Kator Legaz#apple-imac-1998", rooms: [office, bedroom]}
    - {id: "Scopia#apple_pc", rooms: [office, bedroom]}

  potted_plant:
    # Kept: plants in pots at floor-standing size. Left out after review: cut flowers in
    # vases (Tulips "tulips", White lily, Flowers calla lily with roses), empty vases and
    # the vase of dry grass (vase1..5, jar), both Christmas trees, the table-top plants
    # under 0.3 m (Cactus, Little plant, Succulent plant), the Pedestal vase lamp (a
    # lamp), and every Exterior tree, hedge and flower box.
    - {id: "Blend Swap CC-0#augalas", rooms: [living_room, office, hallway]}
    - {id: "Blend Swap CC-0#decorativePlant", rooms: [living_room, dining_room, hallway, office]}
    - {id: "Blend Swap CC-0#orchids", rooms: [living_room, bedroom, bathroom, kitchen]}
    - {id: "Blend Swap CC-0#plant", rooms: [living_room, dining_room, hallway, office]}
    - {id: "Blend Swap CC-BY#decorativePlant", rooms: [living_room, bedroom, hallway, office]}
    - {id: "Blend Swap CC-BY#luckyBamboo", rooms: [living_room, bathroom, kitchen, office]}
    - {id: "Blend Swap CC-BY#mediumIndoorPlant", rooms: [living_room, dining_room, hallway]}
    - {id: "Blend Swap CC-BY#spatifilum", rooms: [living_room, bedroom, hallway, office]}
    - {id: "Blend Swap CC-BY#spider_plant", rooms: [living_room, kitchen, bathroom]}
    - {id: "Blend Swap CC-BY#tulip", rooms: [living_room, dining_room, kitchen]}
    - {id: "Blend Swap CC-BY#yuccaPlant", rooms: [living_room, dining_room, hallway, office]}
    - {id: "Scopia#bonsai-tree", rooms: [living_room, office]}
    - {id: "Scopia#ficus", rooms: [living_room, dining_room, hallway, bedroom, office]}
    - {id: "Scopia#maceta", rooms: [living_room, hallway, dining_room]}

distractors:
  table:
    # Dining and coffee tables. Left out: game tables (pool, table football, table
    # tennis), the children's table, the bar table (Exterior-tagged patio table), the
    # folding table (tagged Outdoor) and Scopia#coffee_table (the render is an ironing
    # board: the catalog mislabels it).
    - {id: "Scopia#black_table", rooms: [dining_room, kitchen, living_room]}
    - {id: "Kator Legaz#glass-dining-table", rooms: [dining_room, living_room]}
    - {id: "Scopia#metal_glass_table", rooms: [dining_room, living_room]}
    - {id: "Blend Swap CC-0#oakTable", rooms: [dining_room, kitchen]}
    - {id: "Scopia#round-table", rooms: [dining_room, kitchen]}
    - {id: "Blend Swap CC-0#table", rooms: [dining_room]}
    - {id: "Blend Swap CC-BY#table", rooms: [dining_room, kitchen]}
    - {id: "Scopia#table3", rooms: [dining_room, kitchen]}
    - {id: "Scopia#table4", rooms: [dining_room, kitchen]}
    - {id: "Scopia#white_kitchen_table", rooms: [kitchen, dining_room]}
    - {id: "Scopia#table-with-leaning-feet", rooms: [dining_room, kitchen]}
    - {id: "Blend Swap CC-0#tableWithTablecloth", rooms: [dining_room, kitchen]}
    - {id: "Blend Swap CC-BY#cafe_set_mota_table", rooms: [kitchen]}
    - {id: "Blend Swap CC-BY#coffeeTable", rooms: [living_room]}
    - {id: "Scopia#saloon_table", rooms: [living_room]}
    - {id: "Scopia#table_wood_and_iron", rooms: [living_room]}
    - {id: "Scopia#coffee-table2", rooms: [living_room]}
    - {id: "Scopia#living_room_table", rooms: [living_room]}
  desk:
    # Left out: the two technical (drafting) tables.
    - {id: "Blend Swap CC-0#desk", rooms: [office, bedroom]}
    - {id: "Blend Swap CC-0#lbDesk", rooms: [office]}
    - {id: "Blend Swap CC-BY#biurko3", rooms: [office, bedroom]}
    - {id: "Blend Swap CC-BY#simpleDesk", rooms: [office, bedroom]}
    - {id: "Blend Swap CC-BY#officeTable", rooms: [office]}
    - {id: "Kator Legaz#custom-desk", rooms: [office]}
    - {id: "Scopia#kids_desk_table", rooms: [bedroom]}
    - {id: "Scopia#kids_wooden_desk", rooms: [bedroom, office]}
    - {id: "Scopia#wooden_office_alder_table", rooms: [office]}
    - {id: "Scopia#wooden_office_pear_table_rect", rooms: [office]}
    - {id: "Scopia#glass_table_office", rooms: [office]}
    - {id: "Scopia#desk_table", rooms: [office]}
    - {id: "Scopia#wooden_table_office", rooms: [office]}
  cabinet:
    - {id: "Blend Swap CC-0#bedsideTable2", rooms: [bedroom]}
    - {id: "Blend Swap CC-BY#bedsideTable", rooms: [bedroom]}
    - {id: "Blend Swap CC-BY#chest", rooms: [bedroom, living_room, hallway]}
    - {id: "Blend Swap CC-BY#dresserWithDrawers", rooms: [bedroom, living_room, dining_room, hallway]}
    - {id: "Scopia#dressing-table", rooms: [bedroom]}
    - {id: "Blend Swap CC-BY#tvStand", rooms: [living_room]}
    - {id: "Blend Swap CC-0#televisionCabinet", rooms: [living_room]}
    - {id: "Kator Legaz#filing-cabinet", rooms: [office]}
    - {id: "Blend Swap CC-0#glassDoorCabinet", rooms: [dining_room, living_room]}
    - {id: "Blend Swap CC-0#modernVanity", rooms: [bathroom]}
  counter:
    # Kitchen base units; the upper (wall) cabinets are left out: they hang at
    # elevation and the placer stands pieces on the floor; so is the Island extension
    # (an open end piece, not a unit on its own).
    - {id: "Blend Swap CC-0#lowerCabinet", rooms: [kitchen]}
    - {id: "Blend Swap CC-BY#kitchenLowerCabinet", rooms: [kitchen]}
    - {id: "Blend Swap CC-0#lowerCornerCabinet", rooms: [kitchen]}
    - {id: "Blend Swap CC-BY#kitchenSmallLowerCabinet", rooms: [kitchen]}
    - {id: "Blend Swap CC-0#drawersCabinet", rooms: [kitchen]}
    - {id: "Blend Swap CC-BY#kitchenDrawersCabinet", rooms: [kitchen]}
    - {id: "Blend Swap CC-0#sinkCabinet", rooms: [kitchen]}
    - {id: "Blend Swap CC-BY#kitchenSink", rooms: [kitchen]}
    - {id: "Blend Swap CC-BY#kitchenIsland", rooms: [kitchen]}
  bathtub:
    - {id: "Blend Swap CC-BY#bath_jay_hardy", rooms: [bathroom]}
    - {id: "Scopia#corner_bathtub", rooms: [bathroom]}
    - {id: "Scopia#islandBath", rooms: [bathroom]}
  sink:
    # Free-standing or pedestal washbasins and vanities. Left out: the wall-hung basins
    # (bathroom3, bathroom4, small_lavatory: catalog elevation above the floor) and the
    # laundry Basin.
    - {id: "Blend Swap CC-0#washbasin", rooms: [bathroom]}
    - {id: "Blend Swap CC-BY#washbasin_jay_hardy", rooms: [bathroom]}
    - {id: "Scopia#bathroom1", rooms: [bathroom]}
    - {id: "Scopia#bathroom_vanity", rooms: [bathroom]}
    - {id: "Scopia#double_vanity", rooms: [bathroom]}
  shelf:
    # Left out: Scopia#kids_shelves (its MTL, kids_shelves_sh3d.mtl, is not in the archive).
    - {id: "Blend Swap CC-0#bookcase", rooms: [living_room, office, bedroom, hallway]}
    - {id: "Blend Swap CC-BY#bookcase", rooms: [living_room, office]}
    - {id: "Scopia#dining_room", rooms: [living_room, dining_room]}
    - {id: "Kator Legaz#full-bookcase", rooms: [living_room, office, bedroom]}
    - {id: "Scopia#office_furniture1", rooms: [office]}
    - {id: "Blend Swap CC-0#shelves", rooms: [living_room, hallway, office]}
    - {id: "Blend Swap CC-0#verticalShelves", rooms: [living_room, bedroom, office, hallway]}
    - {id: "Kator Legaz#utility-shelving", rooms: [kitchen, hallway]}
  wardrobe:
    - {id: "Blend Swap CC-0#wardrobeWithSlidingDoors", rooms: [bedroom]}
    - {id: "Blend Swap CC-BY#wardrobe", rooms: [bedroom, hallway]}
    - {id: "Blend Swap CC-BY#wardrobe2", rooms: [bedroom]}
    - {id: "Scopia#wardrobe1", rooms: [bedroom]}
    - {id: "Blend Swap CC-0#cupboard", rooms: [bedroom, hallway]}
  fridge:
    - {id: "Kator Legaz#fridge", rooms: [kitchen]}
    - {id: "Blend Swap CC-0#largeFridge", rooms: [kitchen]}
    - {id: "Blend Swap CC-0#refrigerator", rooms: [kitchen]}
  lamp:
    # Floor-standing lamps only; table and desk lamps are table-top size.
    - {id: "Scopia#living_lamp", rooms: [living_room, bedroom, office]}
    - {id: "Kator Legaz#pedestal-vase-lamp", rooms: [living_room, bedroom, hallway]}

openings:
  # Doors and windows set in the exterior walls (procedural.openings): the catalog's
  # doorOrWindow models, reviewed on a contact sheet of all 33 of them. A window's sill is
  # its catalog elevation. Interior door gaps stay open (the catalog's doors are closed
  # leaves), so only a front door is built. Left out (below, under excluded): the
  # elevators and their door, the garage doors, the arched windows (the wall above a
  # rectangular opening would show through the arch's corners) and glassDoor2 (renders
  # as a black slab).
  window:
    - {id: "Kator Legaz#window-01", rooms: [bedroom, bathroom, kitchen, office, hallway]}
    - {id: "Kator Legaz#window-08", rooms: [bedroom, kitchen, office, dining_room, hallway]}
    - {id: "Kator Legaz#window-08-02", rooms: [bedroom, kitchen, office, dining_room, living_room]}
    - {id: "Scopia#turn-window", rooms: [bathroom, kitchen, hallway]}
    - {id: "Scopia#window_2x1_medium_with_large_pane", rooms: [bedroom, kitchen, office, living_room, dining_room]}
    - {id: "Scopia#window_2x3_regular", rooms: [bedroom, office, living_room]}
    - {id: "Scopia#window_2x4", rooms: [bedroom, office, living_room, dining_room]}
    # French windows (floor to 2.29 m) and the sliding patio window: living spaces
    - {id: "Scopia#window_2x3", rooms: [living_room, dining_room, bedroom]}
    - {id: "Scopia#window_2x6", rooms: [living_room, dining_room]}
    - {id: "Scopia#window_3x1", rooms: [living_room, dining_room]}
    - {id: "Scopia#window_4x1", rooms: [living_room]}
    - {id: "Scopia#window_4x3", rooms: [living_room, dining_room]}
    - {id: "Scopia#window_4x5", rooms: [living_room, dining_room]}
    - {id: "Scopia#window_2x1_with_sliders", rooms: [living_room, dining_room]}
  door:
    - {id: "Kator Legaz#exterior-door-01", rooms: [hallway, living_room]}
    - {id: "Kator Legaz#exterior-door-02", rooms: [hallway, living_room]}
    - {id: "Kator Legaz#exterior-door-03", rooms: [hallway, living_room]}
    - {id: "Kator Legaz#exterior-door-05", rooms: [hallway, living_room]}
    - {id: "Kator Legaz#exterior-door-07", rooms: [hallway, living_room]}
    - {id: "Scopia#puerta", rooms: [hallway, living_room]}
    - {id: "Scopia#door", rooms: [hallway, living_room]}
    - {id: "Scopia#glass_door", rooms: [hallway, living_room]}
    - {id: "Scopia#double_door", rooms: [living_room]}
    - {id: "Scopia#double_door_2", rooms: [living_room]}
    - {id: "Scopia#double_door_with_little_part", rooms: [hallway, living_room]}

# Models whose name suggests a category they are not (or that cannot be loaded), kept
# here so a later edit does not map them by name again. Tests check that none is mapped.
excluded:
  - {id: "Blend Swap CC-0#toiletPaperDispenser", reason: "a toilet roll holder, not a toilet"}
  - {id: "Kator Legaz#bathroom-tissue", reason: "a toilet roll holder, not a toilet"}
  - {id: "Blend Swap CC-0#toiletBrush", reason: "a toilet brush, not a toilet"}
  - {id: "Blend Swap CC-0#bidet", reason: "a bidet: no seat or cistern, a different fixture"}
  - {id: "Blend Swap CC-0#potty", reason: "a child's plastic potty"}
  - {id: "Blend Swap CC-0#urinal", reason: "a urinal: not fitted in houses"}
  - {id: "Scopia#small-urinal", reason: "a urinal: not fitted in houses"}
  - {id: "Scopia#coffee_table", reason: "renders as an ironing board (catalog mislabel)"}
  - {id: "Scopia#kids_shelves", reason: "its MTL kids_shelves_sh3d.mtl is not in the archive"}
  - {id: "Scopia#hospital-bed", reason: "a hospital bed, not a house's"}
  - {id: "Scopia#air-mattress", reason: "a flat air mattress (0.16 m)"}
  - {id: "Scopia#futon", reason: "a flat floor mattress (0.18 m)"}
  - {id: "Scopia#mezzanine-bed", reason: "a loft bed with stairs and desk; the mattress is above the camera"}
  - {id: "Scopia#convertible-sofa-BZ-opened", reason: "an opened sofa bed: neither sofa nor bed"}
  - {id: "Blend Swap CC-BY#laptop", reason: "a laptop is not a TV or monitor"}
  - {id: "Kator Legaz#apple-ibook-2001", reason: "a laptop is not a TV or monitor"}
  - {id: "Scopia#tv-remote-control", reason: "a remote control"}
  - {id: "Scopia#japanese_style_screen", reason: "a folding partition screen"}
  - {id: "Scopia#intercom_with_screen", reason: "a door intercom"}
  - {id: "Scopia#contemp_living_room", reason: "a shelf wall unit around a small TV"}
  - {id: "Scopia#christmas_tree", reason: "a decorated Christmas tree, seasonal"}
  - {id: "Blend Swap CC-BY#arbolito", reason: "a table-top Christmas tree"}
  - {id: "Scopia#calla_lily_with_roses", reason: "cut flowers in a vase"}
  - {id: "Blend Swap CC-BY#tulips", reason: "cut flowers in a vase"}
  - {id: "Blend Swap CC-BY#white_lily", reason: "cut flowers in a vase"}
  - {id: "Scopia#vase5", reason: "a vase of dry grass"}
  - {id: "Blend Swap CC-BY#succulentPlant", reason: "table-top size (0.11 m)"}
  - {id: "Scopia#ryokanChair", reason: "a floor seat, unrecognisable at agent height"}
  - {id: "Scopia#puff", reason: "a bean bag"}
  - {id: "Blend Swap CC-BY#wheelchair", reason: "a wheelchair"}
  - {id: "Scopia#seat_leon", reason: "a car (Seat Leon)"}
  - {id: "Scopia#elevator", reason: "an elevator car: not in a house"}
  - {id: "Scopia#elevator-door", reason: "an elevator door: not in a house"}
  - {id: "Scopia#garage-door", reason: "a garage door: no room of ours is a garage"}
  - {id: "Scopia#garage-door2", reason: "a garage door: no room of ours is a garage"}
  - {id: "Scopia#window_2x3_arched", reason: "arched: its corners would show the cut opening"}
  - {id: "Scopia#window_2x4_arched", reason: "arched: its corners would show the cut opening"}
  - {id: "Scopia#window_4x3_arched", reason: "arched: its corners would show the cut opening"}
  - {id: "Scopia#glassDoor2", reason: "renders as a black slab"}
