hand_add_tool(hinfo)
hand_add_tool(hphantom)
hand_add_tool(hseg)
hand_add_tool(hsurf)
